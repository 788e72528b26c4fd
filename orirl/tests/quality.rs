//! Quality on synthetic patients (issue 3): 5 trait sets × 40 training sessions, 20 held-out
//! sessions each. Prints the figures it asserts on (`cargo test -p orirl --test quality -- --nocapture`).
mod common;

use orirl::catalogue::Catalogue;
use orirl::features::{ACT_DUR, ACT_GROUP, ACT_STANDING, Group, T, X2, XX, feature_index};
use orirl::inference::{Estimator, InferenceResult, Settings, infer};
use orirl::likelihood::{boltzmann_nll, frequency_nll, uniform_nll};
use orirl::prediction::prediction_experiment;
use orirl::ranking::rank;
use orirl::simulator::Traits;
use orirl::task::Task;

const PRESETS: [&str; 5] = [
    "back_lover",
    "wrist_avoider",
    "variety_seeker",
    "short_sessions",
    "neck_fan",
];

fn group(r: &InferenceResult, g: Group) -> f64 {
    r.theta_centred.theta[ACT_GROUP + g.index()]
}

/// Position of an option in the start-state ranking of a task targeting neither compared group.
fn position(r: &InferenceResult, task: &Task, id: &str) -> usize {
    let ranked = rank(
        &Catalogue::prehab_rsi(),
        task,
        &r.theta,
        r.k_of(&task.name),
        &orirl::features::Counts::default(),
    )
    .unwrap();
    ranked.iter().position(|x| x.option == id).unwrap()
}

fn check_traits(preset: &str, r: &InferenceResult, tasks: &[Task]) -> Vec<String> {
    use Group::*;
    let mut fails = Vec::new();
    let mut need = |ok: bool, what: &str| {
        if !ok {
            fails.push(format!("{preset}: {what}"));
        }
    };
    let th = &r.theta_centred.theta;
    let toes_task = &tasks[5];
    let neck_task = &tasks[0];
    match preset {
        "back_lover" => {
            need(group(r, Back) > 0.0, "likes back");
            need(group(r, Wrists) < 0.0, "dislikes wrists");
            need(th[ACT_STANDING] > 0.0, "likes standing");
            let b = position(r, toes_task, "back.standing");
            need(
                b < position(r, toes_task, "wrists.standing")
                    && b < position(r, toes_task, "wrists.non_standing"),
                "back.standing ranks above wrists",
            );
            need(
                position(r, toes_task, "back.standing")
                    < position(r, toes_task, "back.non_standing"),
                "standing back above lying back",
            );
        }
        "wrist_avoider" => {
            need(group(r, Wrists) < 0.0, "dislikes wrists");
            need(group(r, Toes) < 0.0, "dislikes toes");
            need(
                position(r, neck_task, "wrists.standing") >= 8,
                "wrists in the bottom half",
            );
        }
        "variety_seeker" => {
            let rep: f64 = (0..8).map(|g| th[X2 + g] + th[XX + g]).sum();
            need(rep < 0.0, "repetition costs");
            need(th[ACT_STANDING] < 0.0, "prefers sitting");
        }
        "short_sessions" => {
            let early = (0..4).map(|b| th[T + b]).sum::<f64>() / 4.0;
            let late = (5..11).map(|b| th[T + b]).sum::<f64>() / 6.0;
            need(late < early, "late time buckets cost");
            need(
                th[ACT_DUR] > th[ACT_DUR + 2] && th[ACT_DUR] > th[ACT_DUR + 3],
                "prefers short activities",
            );
            need(group(r, Hips) > 0.0, "likes hips");
        }
        "neck_fan" => {
            need(group(r, Neck) > 0.0, "likes neck");
            need(group(r, Traps) > 0.0, "likes traps");
            need(group(r, Hamstrings) < 0.0, "dislikes hamstrings");
            need(th[ACT_STANDING] < 0.0, "prefers sitting");
            let n = position(r, toes_task, "neck.non_standing");
            need(
                n < position(r, toes_task, "neck.standing"),
                "seated neck above standing neck",
            );
            need(
                n < position(r, toes_task, "hamstrings.non_standing"),
                "neck above hamstrings",
            );
        }
        _ => unreachable!(),
    }
    fails
}

#[test]
fn synthetic_patients_are_recovered_and_predicted_better_than_baselines() {
    let cat = Catalogue::prehab_rsi();
    let mm_settings = Settings::builder()
        .estimator(Estimator::MaxMargin)
        .build()
        .unwrap();
    let default = Settings::default();
    let mut fails = Vec::new();
    println!("held-out NLL per action (20 sessions each; training 40 sessions over 6 tasks)");
    println!(
        "{:<15} {:>8} {:>8} {:>8} {:>8} {:>8}   {:>6} {:>6}",
        "patient", "default", "maxmarg", "uniform", "freq", "truth", "α", "ms"
    );
    let mut sums = [0.0f64; 5];
    for (i, preset) in PRESETS.iter().enumerate() {
        let (tasks, obs) = common::sessions(preset, 100 + i as u64, 60, 600.0);
        let (train, test) = obs.split_at(40);
        let r = infer(&default, &cat, &tasks, train, &mut |_| {}).unwrap();
        let mm = infer(&mm_settings, &cat, &tasks, train, &mut |_| {}).unwrap();
        let opts = default.planner;
        let nll = boltzmann_nll(&cat, &tasks, &r.theta, &r.k, test, Some(r.alpha), opts)
            .unwrap()
            .total
            .mean_per_action;
        let mm_nll = boltzmann_nll(&cat, &tasks, &mm.theta, &mm.k, test, Some(mm.alpha), opts)
            .unwrap()
            .total
            .mean_per_action;
        let uni = uniform_nll(&cat, test);
        let freq = frequency_nll(&cat, train, test);
        let traits = Traits::preset(preset).unwrap();
        let true_k = tasks
            .iter()
            .map(|t| (t.name.clone(), traits.k(&t.name)))
            .collect();
        let truth = boltzmann_nll(
            &cat,
            &tasks,
            &traits.theta(),
            &true_k,
            test,
            Some(traits.rationality),
            opts,
        )
        .unwrap()
        .total
        .mean_per_action;
        println!(
            "{preset:<15} {nll:>8.3} {mm_nll:>8.3} {uni:>8.3} {freq:>8.3} {truth:>8.3}   {:>6.2} {:>6.0}",
            r.alpha, r.timings.total_ms
        );
        for (s, v) in sums.iter_mut().zip([nll, mm_nll, uni, freq, truth]) {
            *s += v / PRESETS.len() as f64;
        }
        if !(nll < uni - 0.5 && nll < freq - 0.2) {
            fails.push(format!("{preset}: held-out NLL {nll:.3} not clearly below uniform {uni:.3} and frequency {freq:.3}"));
        }
        if nll > mm_nll {
            fails.push(format!(
                "{preset}: default {nll:.3} worse than max-margin {mm_nll:.3}"
            ));
        }
        let own = check_traits(preset, &r, &tasks);
        let mm_misses = check_traits(preset, &mm, &tasks);
        println!(
            "    trait checks missed: default {:?}, max-margin {:?}",
            own, mm_misses
        );
        fails.extend(own);

        // Convergence of the default estimator (thesis Figs 5.4, 5.5).
        let it = &r.iterations;
        let nlls: Vec<String> = it
            .iter()
            .map(|x| format!("{:.2}", x.nll.total.mean_per_action))
            .collect();
        let mses: Vec<String> = it
            .iter()
            .map(|x| format!("{:.3}", x.mse_to_final))
            .collect();
        println!(
            "    default NLL by iteration [{}], MSE to final θ [{}]",
            nlls.join(" "),
            mses.join(" ")
        );
        let mm_mses: Vec<String> = mm
            .iterations
            .iter()
            .map(|x| format!("{:.3}", x.mse_to_final))
            .collect();
        let mm_nlls: Vec<String> = mm
            .iterations
            .iter()
            .map(|x| format!("{:.2}", x.nll.total.mean_per_action))
            .collect();
        println!("    max-margin NLL by iteration [{}]", mm_nlls.join(" "));
        println!(
            "    max-margin MSE to final θ [{}] converged={}",
            mm_mses.join(" "),
            mm.converged
        );
        if it.len() < 3 || it[1].nll.total.mean_per_action > it[0].nll.total.mean_per_action - 0.3 {
            fails.push(format!(
                "{preset}: NLL does not drop sharply after the first iteration"
            ));
        }
        let settled = it.get(5).or(it.last()).unwrap().mse_to_final;
        if settled > 0.05 * it[0].mse_to_final.max(1e-9) {
            fails.push(format!(
                "{preset}: θ not settled by iteration 5 (MSE {settled:.4} vs {:.4} at start)",
                it[0].mse_to_final
            ));
        }
        let _ = feature_index("act.standing");
    }
    println!(
        "{:<15} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3}",
        "mean", sums[0], sums[1], sums[2], sums[3], sums[4]
    );
    assert!(fails.is_empty(), "{fails:#?}");
}

/// Thesis Fig. 5.3: learn from the first n sessions, predict session n+1's duration.
#[test]
fn duration_prediction_error_falls_with_more_sessions() {
    let cat = Catalogue::prehab_rsi();
    let settings = Settings::builder()
        .likelihood_iterations(3)
        .build()
        .unwrap();
    let n_sessions = 13;
    let mut by_n = vec![0.0f64; n_sessions - 1];
    let patients = ["short_sessions", "back_lover", "neck_fan"];
    for (i, p) in patients.iter().enumerate() {
        let (tasks, obs) = common::sessions(p, 300 + i as u64, n_sessions, 600.0);
        let pts = prediction_experiment(&settings, &cat, &tasks, &obs).unwrap();
        assert_eq!(pts.len(), n_sessions - 1);
        for pt in &pts {
            by_n[pt.n - 1] += pt.squared_error / patients.len() as f64;
        }
    }
    let fmt: Vec<String> = by_n.iter().map(|e| format!("{:.0}", e.sqrt())).collect();
    println!(
        "root mean squared duration error (s) by sessions seen n = 1..{}: [{}]",
        n_sessions - 1,
        fmt.join(" ")
    );
    let half = by_n.len() / 2;
    let first = by_n[..half].iter().sum::<f64>() / half as f64;
    let second = by_n[half..].iter().sum::<f64>() / (by_n.len() - half) as f64;
    println!("mean squared error, first half {first:.0} s², second half {second:.0} s²");
    assert!(second < first, "error falls with n on average");
}

//! Drift detection on simulated patients (issue 16): how soon a change is flagged, how often a
//! stable patient is, and how much of the held-out NLL gap to the new truth the drift-aware
//! model closes after a swap. Prints the figures it asserts on
//! (`cargo test -p orirl --test drift -- --nocapture`).
use orirl::catalogue::Catalogue;
use orirl::contrasts::Contrasts;
use orirl::drift::{DriftCheck, DriftSettings, HistoryFit, check};
use orirl::features::{Group, N_FEATURES};
use orirl::inference::{InferenceResult, Observation, Settings, infer};
use orirl::likelihood::boltzmann_nll;
use orirl::simulator::{SimulatedPatient, Traits};
use orirl::task::Task;
use orirl::trajectory::Trajectory;
use std::collections::BTreeMap;

/// Sessions are one a day in these tests, so the 21-day window holds 21 sessions before its
/// clamp to `max_window`.
const LENGTH: f64 = 600.0;

/// The traits with liked and disliked groups swapped and the standing preference flipped.
fn swapped(t: &Traits) -> Traits {
    Traits {
        liked_groups: t.disliked_groups.clone(),
        disliked_groups: t.liked_groups.clone(),
        standing_preference: -t.standing_preference,
        name: format!("{} swapped", t.name),
        ..t.clone()
    }
}

/// `n` sessions cycling through the six prehab tasks, under `before` for the first `change`
/// and under `after` from then on.
fn sessions(
    before: &Traits,
    after: &Traits,
    change: usize,
    n: usize,
    seed: u64,
) -> (Vec<Task>, Vec<Observation>) {
    let tasks = Task::prehab_tasks(LENGTH);
    let cat = Catalogue::prehab_rsi();
    let mut a = SimulatedPatient::new(before.clone(), cat.clone(), seed).unwrap();
    let mut b = SimulatedPatient::new(after.clone(), cat.clone(), seed ^ 0x5eed).unwrap();
    let obs = (0..n)
        .map(|i| {
            let task = &tasks[i % tasks.len()];
            let p = if i < change { &mut a } else { &mut b };
            Observation {
                task: task.name.clone(),
                trajectory: Trajectory::from_record(&p.run_session(task).record, &cat, LENGTH)
                    .unwrap(),
            }
        })
        .collect();
    (tasks, obs)
}

/// Runs per preset: `default`, or `ORIRL_DRIFT_SEEDS` to measure on more (the README's figures).
fn seeds(default: u64) -> u64 {
    std::env::var("ORIRL_DRIFT_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn run(tasks: &[Task], obs: &[Observation]) -> DriftCheck {
    let days: Vec<f64> = (0..obs.len()).map(|i| i as f64).collect();
    check(
        &Settings::default(),
        &DriftSettings::default(),
        &Catalogue::prehab_rsi(),
        tasks,
        obs,
        Some(&days),
        None,
    )
    .unwrap()
}

/// The presets whose swap is the case (liked and disliked groups swap, standing flips
/// where there is a standing preference). `short_sessions` (one liked group, no standing
/// preference) and `variety_seeker` (no liked group) swap too little to be this case.
const CHANGING: [&str; 3] = ["back_lover", "neck_fan", "wrist_avoider"];

/// (a) A patient whose θ swaps after session 20 is flagged within `BOUND` sessions of the
/// change (checked every second session; measured: 4–8).
const BOUND: usize = 12;

#[test]
fn a_swap_is_flagged_within_the_stated_number_of_sessions() {
    let change = 20;
    let mut delays = Vec::new();
    for (i, p) in CHANGING.iter().enumerate() {
        for seed in 0..seeds(3) {
            let t = Traits::preset(p).unwrap();
            let (tasks, obs) = sessions(
                &t,
                &swapped(&t),
                change,
                change + BOUND,
                500 + 1000 * i as u64 + seed,
            );
            let mut delay = None;
            for d in (2..=BOUND).step_by(2) {
                let r = run(&tasks, &obs[..change + d]);
                if r.significant {
                    delay = Some(d);
                    break;
                }
            }
            println!("{p} seed {seed}: flagged {delay:?} sessions after the change");
            delays.push((p.to_string(), delay));
        }
    }
    let found: Vec<usize> = delays.iter().filter_map(|d| d.1).collect();
    let mut hist = std::collections::BTreeMap::new();
    found.iter().for_each(|d| *hist.entry(*d).or_insert(0) += 1);
    println!(
        "detection delay (sessions after the change, checked every 2nd): {hist:?} over {} runs, mean {:.1}, max {:?} (bound {BOUND})",
        delays.len(),
        found.iter().sum::<usize>() as f64 / found.len().max(1) as f64,
        found.iter().max()
    );
    assert!(delays.iter().all(|d| d.1.is_some()), "{delays:?}");
}

/// The exact (Clopper–Pearson) one-sided 95 % upper bound on a rate seen `k` times in `n` runs:
/// the p at which P(X ≤ k) = 0.05.
fn upper_bound(k: usize, n: usize) -> f64 {
    let cdf = |p: f64| {
        let mut term = (1.0 - p).powi(n as i32); // P(X = 0)
        let mut sum = term;
        for i in 0..k {
            term *= (n - i) as f64 / (i + 1) as f64 * p / (1.0 - p);
            sum += term;
        }
        sum
    };
    let (mut lo, mut hi) = (k as f64 / n as f64, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) > 0.05 { lo = mid } else { hi = mid }
    }
    lo
}

#[test]
fn a_stable_patient_is_rarely_flagged() {
    let presets = Traits::PRESETS;
    let mut flagged = 0;
    let mut runs = 0;
    let mut gains = Vec::new();
    for (i, p) in presets.iter().enumerate() {
        for seed in 0..seeds(10) {
            let t = Traits::preset(p).unwrap();
            // Histories of 24 to 47 sessions: the check needs 21.
            let n = 24 + (seed % 24) as usize;
            let (tasks, obs) = sessions(&t, &t, 0, n, 90_000 + 1000 * i as u64 + seed);
            let r = run(&tasks, &obs);
            runs += 1;
            flagged += r.significant as usize;
            gains.push((r.gain.unwrap(), r.z.unwrap()));
        }
    }
    let worst = gains.iter().map(|g| g.1).fold(f64::NEG_INFINITY, f64::max);
    let upper = upper_bound(flagged, runs);
    println!(
        "stable: {flagged} of {runs} flagged (one-sided 95 % upper bound {:.1} %); largest z {worst:.2} (threshold {})",
        100.0 * upper,
        DriftSettings::default().z
    );
    println!("    (gain, z): {gains:.2?}");
    assert!(runs >= 60);
    assert!(flagged * 20 < runs, "{flagged} of {runs}");
}

fn nll(
    tasks: &[Task],
    theta: &[f64],
    k: &BTreeMap<String, f64>,
    alpha: f64,
    test: &[Observation],
) -> f64 {
    boltzmann_nll(
        &Catalogue::prehab_rsi(),
        tasks,
        theta,
        k,
        test,
        Some(alpha),
        Settings::default().planner,
    )
    .unwrap()
    .total
    .mean_per_action
}

/// The new truth's trait signs θ gets right: liked groups' appeal positive, disliked ones'
/// negative, the standing contrast's sign where there is a preference. (right, of)
fn signs(truth: &Traits, theta: &[f64]) -> (usize, usize) {
    let th: [f64; N_FEATURES] = std::array::from_fn(|i| theta[i]);
    let c = Contrasts::of(&th);
    let mut checks: Vec<bool> = Vec::new();
    checks.extend(
        truth
            .liked_groups
            .iter()
            .map(|&g: &Group| c.appeal(g) > 0.0),
    );
    checks.extend(
        truth
            .disliked_groups
            .iter()
            .map(|&g: &Group| c.appeal(g) < 0.0),
    );
    if truth.standing_preference != 0.0 {
        checks.push(c.standing * truth.standing_preference > 0.0);
    }
    (checks.iter().filter(|&&b| b).count(), checks.len())
}

/// A preset's held-out NLLs (whole history, drift-aware, truth), trait signs right (whole,
/// drift-aware) and whether the swap was flagged.
type Row = (&'static str, [f64; 3], (usize, usize), (usize, usize), bool);

/// (c) 40 training sessions whose traits swap after 20, judged on 20 more of the new traits.
/// Asserted on the swap case ([`CHANGING`]); the two presets that barely change are printed.
#[test]
fn after_a_swap_the_drift_aware_model_closes_most_of_the_gap_to_the_new_truth() {
    let presets = [
        "back_lover",
        "wrist_avoider",
        "neck_fan",
        "variety_seeker",
        "short_sessions",
    ];
    let cat = Catalogue::prehab_rsi();
    let mut rows: Vec<Row> = Vec::new();
    println!("held-out NLL per choice after a swap at 20 of 40 sessions (20 held-out sessions)");
    println!(
        "{:<15} {:>8} {:>8} {:>8}  signs whole/drift  flagged",
        "patient", "whole", "drift", "truth"
    );
    for (i, &p) in presets.iter().enumerate() {
        let t = Traits::preset(p).unwrap();
        let new = swapped(&t);
        let (tasks, obs) = sessions(&t, &new, 20, 60, 700 + i as u64);
        let (train, test) = obs.split_at(40);
        let whole: InferenceResult =
            infer(&Settings::default(), &cat, &tasks, train, &mut |_| {}).unwrap();
        let started = std::time::Instant::now();
        let d = run(&tasks, train);
        let check_ms = started.elapsed().as_secs_f64() * 1e3;
        let m = d.ranking_model(&whole);
        let (theta, alpha) = (m.theta, m.alpha);
        let k: BTreeMap<String, f64> = tasks
            .iter()
            .map(|t| (t.name.clone(), m.k_of(&t.name)))
            .collect();
        let true_k = tasks
            .iter()
            .map(|x| (x.name.clone(), new.k(&x.name)))
            .collect();
        let nlls = [
            nll(&tasks, &whole.theta, &whole.k, whole.alpha, test),
            nll(&tasks, theta, &k, alpha, test),
            nll(&tasks, &new.theta(), &true_k, new.rationality, test),
        ];
        let (sw, sd) = (signs(&new, &whole.theta), signs(&new, theta));
        println!(
            "{p:<15} {:>8.3} {:>8.3} {:>8.3}  {}/{} {}/{}  {} ({}; check {check_ms:.0} ms, fit {:.0} ms)",
            nlls[0],
            nlls[1],
            nlls[2],
            sw.0,
            sw.1,
            sd.0,
            sd.1,
            d.significant,
            d.reason,
            whole.timings.total_ms
        );
        rows.push((p, nlls, sw, sd, d.significant));
    }
    let summary = |name: &str, pick: &dyn Fn(&str) -> bool| {
        let sel: Vec<_> = rows.iter().filter(|r| pick(r.0)).collect();
        let mean = |j: usize| sel.iter().map(|r| r.1[j]).sum::<f64>() / sel.len() as f64;
        let (w, d, t) = (mean(0), mean(1), mean(2));
        let closed = (w - d) / (w - t);
        let add = |signs: &dyn Fn(&Row) -> (usize, usize)| {
            sel.iter().fold((0, 0), |a, r| {
                let (x, n) = signs(r);
                (a.0 + x, a.1 + n)
            })
        };
        let (sw, sd) = (add(&|r| r.2), add(&|r| r.3));
        println!(
            "{name:<15} {w:>8.3} {d:>8.3} {t:>8.3}  {}/{} {}/{}  gap closed {:.0} %",
            sw.0,
            sw.1,
            sd.0,
            sd.1,
            100.0 * closed
        );
        (closed, sd)
    };
    let (closed, signs_right) = summary("mean, swap case", &|p| CHANGING.contains(&p));
    summary("mean, all five", &|_| true);
    assert!(
        rows.iter().filter(|r| CHANGING.contains(&r.0)).all(|r| r.4),
        "every swap is flagged"
    );
    assert!(closed > 0.5, "closed {closed}");
    assert_eq!(signs_right.0, signs_right.1);
}

#[test]
fn short_histories_are_not_tested_and_bad_days_are_refused() {
    let t = Traits::preset("back_lover").unwrap();
    let (tasks, obs) = sessions(&t, &t, 0, 20, 1);
    let r = run(&tasks, &obs);
    assert!(!r.tested && !r.significant && r.recent.is_none(), "{r:?}");
    assert!(r.reason.contains("needs at least 21"), "{}", r.reason);
    let cat = Catalogue::prehab_rsi();
    let s = Settings::default();
    let d = DriftSettings::default();
    let err = check(&s, &d, &cat, &tasks, &obs, Some(&[1.0, 2.0]), None).unwrap_err();
    assert!(err.to_string().contains("days"), "{err}");
    let mut days: Vec<f64> = (0..obs.len()).map(|i| i as f64).collect();
    days.swap(3, 4);
    let err = check(&s, &d, &cat, &tasks, &obs, Some(&days), None).unwrap_err();
    assert!(err.to_string().contains("oldest first"), "{err}");
}

#[test]
fn the_window_is_three_weeks_of_sessions_within_its_clamp() {
    let s = DriftSettings::default();
    // One session a day: 21 sessions in three weeks, clamped to 12.
    let daily: Vec<f64> = (0..40).map(f64::from).collect();
    assert_eq!(orirl::drift::window_size(&s, Some(&daily), 35), 12);
    // One every three days: 7 sessions in three weeks, raised to 8.
    let sparse: Vec<f64> = (0..40).map(|i| 3.0 * f64::from(i)).collect();
    assert_eq!(orirl::drift::window_size(&s, Some(&sparse), 35), 8);
    // Every other day: 10 sessions in three weeks, within the clamp.
    let alt: Vec<f64> = (0..40).map(|i| 2.0 * f64::from(i)).collect();
    assert_eq!(orirl::drift::window_size(&s, Some(&alt), 35), 10);
    assert_eq!(orirl::drift::window_size(&s, None, 35), 12);
}

#[test]
fn the_upper_bound_is_clopper_pearsons() {
    // None in n: 1 − 0.05^(1/n); 2 in 240: 2.6 % (tables).
    assert!((upper_bound(0, 60) - (1.0 - 0.05f64.powf(1.0 / 60.0))).abs() < 1e-9);
    assert!(
        (upper_bound(2, 240) - 0.0260).abs() < 5e-4,
        "{}",
        upper_bound(2, 240)
    );
}

/// A model of fewer of the history's sessions (a first job's last prediction rung) is where the
/// check's whole-history fit starts, not that model: the check equals one given the fit of the
/// whole history started there.
#[test]
fn a_model_of_fewer_sessions_starts_the_whole_history_fit() {
    let t = Traits::preset("back_lover").unwrap();
    let (tasks, obs) = sessions(&t, &t, 0, 24, 17);
    let (s, d, cat) = (
        Settings::default(),
        DriftSettings::default(),
        Catalogue::prehab_rsi(),
    );
    let days: Vec<f64> = (0..obs.len()).map(|i| i as f64).collect();
    let history = obs.len() - d.held_out;
    let fewer =
        orirl::inference::infer(&s, &cat, &tasks, &obs[..history - 2], &mut |_| {}).unwrap();
    let whole =
        orirl::inference::infer_from(&s, &cat, &tasks, &obs[..history], &fewer, &mut |_| {})
            .unwrap();
    let check_given = |model, held_out| {
        let fit = HistoryFit { model, held_out };
        check(&s, &d, &cat, &tasks, &obs, Some(&days), Some(fit)).unwrap()
    };
    let check_with = |model| check_given(model, None);
    let (from_fewer, given_whole) = (check_with(&fewer), check_with(&whole));
    assert!(from_fewer.tested);
    assert_eq!(from_fewer.whole_nll, given_whole.whole_nll);
    assert_eq!(from_fewer.gain, given_whole.gain);
    // Held-out NLLs given with a model of fewer sessions are not the whole model's: not read.
    let zeros: Vec<Vec<f64>> = obs[history..]
        .iter()
        .map(|o| vec![0.0; o.trajectory.choices().len()])
        .collect();
    assert_eq!(check_given(&fewer, Some(&zeros)), from_fewer);
    // With the whole model they are what it judges that model by (here: perfect predictions),
    // and of the wrong shape they are not read.
    assert_eq!(check_given(&whole, Some(&zeros)).whole_nll, Some(0.0));
    assert_eq!(check_given(&whole, Some(&zeros[1..])), given_whole);
    // And not the model of fewer sessions itself, which predicts the newest ones differently.
    let mut as_if_whole = fewer.clone();
    as_if_whole.sessions = history;
    assert_ne!(check_with(&as_if_whole).whole_nll, from_fewer.whole_nll);
}

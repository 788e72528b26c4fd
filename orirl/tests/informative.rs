//! Which advice teaches most (issue 16): on simulated patients, scheduling each next session
//! under the advice set the model suggests shrinks its posterior faster than round-robin. Prints
//! both curves (`cargo test -p orirl --test informative -- --nocapture`).
use orirl::catalogue::Catalogue;
use orirl::inference::{Observation, Settings, infer};
use orirl::informative::{Quantities, annotate};
use orirl::simulator::{SimulatedPatient, Traits};
use orirl::task::Task;
use orirl::trajectory::Trajectory;

const PRESETS: [&str; 5] = [
    "back_lover",
    "wrist_avoider",
    "neck_fan",
    "variety_seeker",
    "short_sessions",
];
/// Sessions before the policies differ (one per advice set), and sessions each policy adds.
const START: usize = 6;
const ADDED: usize = 12;
/// Seed of the first patient of each group of the presets (the others follow). Three groups,
/// 15 patients: the curves of one group of 5 are within the refits' noise of each other (the
/// group at 40 alone was 1.065 against 1.067 before the likelihood fit was preconditioned and
/// 1.076 against 1.067 after; over six groups the suggested schedule won four both times).
const SEEDS: [u64; 3] = [40, 140, 240];

#[derive(Clone, Copy, PartialEq, Debug)]
enum Policy {
    Suggested,
    RoundRobin,
}

/// The geometric-mean posterior standard deviation of the quantities advice sets are about
/// (every k, every targeted group's appeal), in the model's behavioural units, after each added
/// session (START + n sessions, n = 0 … ADDED), and the advice sets chosen.
fn curve(preset: &str, seed: u64, policy: Policy) -> (Vec<f64>, Vec<String>) {
    let cat = Catalogue::prehab_rsi();
    let tasks = Task::prehab_tasks(600.0);
    let settings = Settings::default();
    let mut patient =
        SimulatedPatient::new(Traits::preset(preset).unwrap(), cat.clone(), seed).unwrap();
    let mut obs: Vec<Observation> = Vec::new();
    let mut run = |task: &Task, obs: &mut Vec<Observation>| {
        let record = patient.run_session(task).record;
        obs.push(Observation {
            task: task.name.clone(),
            trajectory: Trajectory::from_record(&record, &cat, 600.0).unwrap(),
        });
    };
    for t in &tasks {
        run(t, &mut obs);
    }
    let (mut sds, mut chosen) = (Vec::new(), Vec::new());
    for n in 0..=ADDED {
        let mut r = infer(&settings, &cat, &tasks, &obs, &mut |_| {}).unwrap();
        let posterior = annotate(&settings, &cat, &tasks, &obs, &mut r, None, None).unwrap();
        let quantities = Quantities::of(&posterior).unwrap();
        sds.push(quantities.geometric_sd(&posterior, None).unwrap());
        if n == ADDED {
            break;
        }
        let next = match policy {
            Policy::Suggested => {
                let best = &r.next_session.as_ref().unwrap().best().unwrap().advice_set;
                tasks.iter().find(|t| &t.name == best).unwrap()
            }
            Policy::RoundRobin => &tasks[(START + n) % tasks.len()],
        };
        chosen.push(next.name.clone());
        run(next, &mut obs);
    }
    (sds, chosen)
}

#[test]
fn scheduling_the_suggested_advice_set_shrinks_the_posterior_faster_than_round_robin() {
    let mut mean = [vec![0.0; ADDED + 1], vec![0.0; ADDED + 1]];
    let patients = (PRESETS.len() * SEEDS.len()) as f64;
    for (preset, seed) in SEEDS.iter().flat_map(|s| PRESETS.iter().zip(*s..)) {
        for (p, policy) in [Policy::Suggested, Policy::RoundRobin].iter().enumerate() {
            let (sds, chosen) = curve(preset, seed, *policy);
            println!(
                "{preset} {policy:?}: {:?}",
                sds.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>()
            );
            if *policy == Policy::Suggested {
                println!("  suggested: {}", chosen.join(", "));
            }
            for (m, v) in mean[p].iter_mut().zip(&sds) {
                *m += v / patients;
            }
        }
    }
    println!(
        "\nGeometric-mean posterior sd of K and the target groups' appeal (mean of {patients} patients)"
    );
    println!("| sessions | suggested | round-robin |");
    println!("|---|---|---|");
    for (n, (a, b)) in mean[0].iter().zip(&mean[1]).enumerate() {
        println!("| {} | {a:.3} | {b:.3} |", START + n);
    }
    // Faster: a lower posterior spread on average over the added sessions (single points move
    // with each refit; the mean over the curve is what scheduling buys).
    let area = |c: &[f64]| c[1..].iter().sum::<f64>() / ADDED as f64;
    println!(
        "mean over the {ADDED} added sessions: suggested {:.3}, round-robin {:.3}",
        area(&mean[0]),
        area(&mean[1])
    );
    assert!(
        area(&mean[0]) < area(&mean[1]),
        "suggested {:?} vs round-robin {:?}",
        mean[0],
        mean[1]
    );
}

#[test]
fn an_advice_set_never_tried_teaches_most_and_sharpens_its_own_k() {
    let cat = Catalogue::prehab_rsi();
    let tasks = Task::prehab_tasks(600.0);
    let settings = Settings::default();
    let mut patient =
        SimulatedPatient::new(Traits::preset("back_lover").unwrap(), cat.clone(), 5).unwrap();
    // Two sessions of every advice set but the last (toes).
    let obs: Vec<Observation> = (0..10)
        .map(|i| {
            let task = &tasks[i % 5];
            let record = patient.run_session(task).record;
            Observation {
                task: task.name.clone(),
                trajectory: Trajectory::from_record(&record, &cat, 600.0).unwrap(),
            }
        })
        .collect();
    let mut r = infer(&settings, &cat, &tasks, &obs, &mut |_| {}).unwrap();
    annotate(&settings, &cat, &tasks, &obs, &mut r, None, None).unwrap();
    let next = r.next_session.as_ref().unwrap();
    let best = next.best().unwrap();
    assert_eq!(best.advice_set, "limited_hallux_dorsiflexion", "{next:#?}");
    assert!(
        next.advice
            .windows(2)
            .all(|w| w[0].information_gain >= w[1].information_gain)
    );
    assert!(
        next.advice
            .iter()
            .all(|a| a.information_gain >= 0.0 && a.sd_shrink < 1.0)
    );
    // Its own k was known only from the prior; one session pins it down a good deal.
    let k = best
        .own
        .iter()
        .find(|q| q.key == "k.limited_hallux_dorsiflexion")
        .unwrap();
    assert!(k.sd_after < 0.8 * k.sd_before, "{k:?}");
    // Every k and each targeted group is judged; the uncertainty names every contrast and k.
    assert_eq!(next.quantities.len(), 6 + 8);
    let u = r.uncertainty.as_ref().unwrap();
    assert_eq!(u.contrasts.len(), 15);
    assert_eq!(u.k.len(), 6);
    assert!(u.k.iter().all(|i| i.sd > 0.0 && i.sd.is_finite()));
    // The untried set's k is the least certain.
    let untried = u.get("limited_hallux_dorsiflexion").unwrap().sd;
    assert!(u.k.iter().all(|i| i.sd <= untried), "{:?}", u.k);
}

//! Calibration of the reported uncertainty (issue 16) on simulated patients with known θ: the
//! share of true contrasts inside their 90 % intervals, per estimator. Prints the table it
//! asserts on (`cargo test -p orirl --test calibration -- --nocapture`).
mod common;

use orirl::catalogue::Catalogue;
use orirl::contrasts::Contrasts;
use orirl::inference::{Estimator, Settings, infer};
use orirl::laplace;
use orirl::simulator::Traits;
use orirl::uncertainty::{LEVEL, contrast_keys, contrast_values};

const PRESETS: [&str; 5] = [
    "back_lover",
    "wrist_avoider",
    "variety_seeker",
    "short_sessions",
    "neck_fan",
];

/// Sessions per simulated patient, and simulated patients per preset (different seeds).
const SESSIONS: usize = 24;
const SEEDS: [u64; 2] = [11, 12];

#[derive(Default)]
struct Tally {
    inside: usize,
    total: usize,
    k_inside: usize,
    k_total: usize,
    per_key: std::collections::BTreeMap<String, (usize, usize)>,
}

#[test]
fn ninety_percent_intervals_cover_the_true_contrasts_80_to_97_percent_of_the_time() {
    let cat = Catalogue::prehab_rsi();
    let mut rows = Vec::new();
    for estimator in [Estimator::Likelihood, Estimator::MaxMargin] {
        let settings = Settings::builder().estimator(estimator).build().unwrap();
        let mut t = Tally::default();
        for preset in PRESETS {
            for seed in SEEDS {
                let traits = Traits::preset(preset).unwrap();
                let (tasks, obs) = common::sessions(preset, seed, SESSIONS, 600.0);
                let r = infer(&settings, &cat, &tasks, &obs, &mut |_| {}).unwrap();
                let u = laplace::of_result(&settings, &cat, &tasks, &obs, &r).unwrap();
                // Only α·θ and α·K are identified: the truth in the model's units is α_true·θ/α̂.
                let scale = traits.rationality / r.alpha;
                let th: [f64; 54] = std::array::from_fn(|f| scale * traits.theta()[f]);
                let truth = contrast_values(&Contrasts::of(&th));
                for (i, key) in contrast_keys().iter().enumerate() {
                    let iv = u.get(key).unwrap();
                    let (lo, hi) = iv.bounds(LEVEL);
                    let inside = lo <= truth[i] && truth[i] <= hi;
                    t.inside += inside as usize;
                    t.total += 1;
                    let e = t.per_key.entry(key.clone()).or_default();
                    e.0 += inside as usize;
                    e.1 += 1;
                }
                for task in &tasks {
                    let iv = u.get(&task.name).unwrap();
                    let (lo, hi) = iv.bounds(LEVEL);
                    let truth = scale * traits.k(&task.name);
                    t.k_inside += (lo <= truth && truth <= hi) as usize;
                    t.k_total += 1;
                }
            }
        }
        rows.push((estimator, t));
    }
    println!(
        "\n90 % interval coverage of the true contrasts ({} patients × {SESSIONS} sessions)",
        PRESETS.len() * SEEDS.len()
    );
    println!("| estimator | contrasts inside | share | k inside | share |");
    println!("|---|---|---|---|---|");
    for (e, t) in &rows {
        println!(
            "| {} | {} / {} | {:.1} % | {} / {} | {:.1} % |",
            e.as_str(),
            t.inside,
            t.total,
            100.0 * t.inside as f64 / t.total as f64,
            t.k_inside,
            t.k_total,
            100.0 * t.k_inside as f64 / t.k_total as f64
        );
    }
    for (e, t) in &rows {
        let per: Vec<String> = t
            .per_key
            .iter()
            .map(|(k, (a, b))| format!("{k} {a}/{b}"))
            .collect();
        println!("{}: {}", e.as_str(), per.join(", "));
    }
    for (e, t) in &rows {
        let share = t.inside as f64 / t.total as f64;
        assert!((0.80..=0.97).contains(&share), "{}: {share}", e.as_str());
    }
}

//! How far the robot's memory-capped planner (`ranking::ROBOT_PLANNER`) is from the exact one:
//! ranks 6 states of a session under 20 random models both ways and prints how often the best
//! option agrees, the largest score difference, and this process's VmRSS.
//!
//! `cargo run --release -p robot-agent --example beam_vs_exact -- [max_exact_states] [beam] [x]`
//! (with a third argument the exact planner is run as well).
use orirl::catalogue::Catalogue;
use orirl::features::{Group, N_FEATURES};
use orirl::planner::PlannerOptions;
use orirl::ranking::Ranker;
use orirl::task::Task;
use orirl::trajectory::{Activity, SessionSoFar};
use rand::{RngExt, SeedableRng};

fn rss() -> String {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .find(|l| l.starts_with("VmRSS"))
        .unwrap()
        .to_string()
}

fn main() {
    let cat = Catalogue::prehab_rsi();
    let task = Task::new("pelvic_tilt", vec![Group::Back], 600.0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let max: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(20000);
    let beam: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(256);
    let exact_mode = std::env::args().nth(3).is_some();
    let (mut top1, mut n, mut maxgap) = (0, 0, 0.0f64);
    for trial in 0..20 {
        let theta: Vec<f64> = (0..N_FEATURES)
            .map(|_| rng.random_range(-1.0..1.0) * 0.5)
            .collect();
        let mut approx = Ranker::new(
            &cat,
            &task,
            &theta,
            1.0,
            PlannerOptions {
                max_exact_states: max,
                beam_width: beam,
            },
        )
        .unwrap();
        let mut exact = if exact_mode {
            Some(Ranker::new(&cat, &task, &theta, 1.0, PlannerOptions::default()).unwrap())
        } else {
            None
        };
        let mut state = SessionSoFar::default();
        for step in 0..6 {
            let a = approx.rank(&state).unwrap();
            if let Some(e) = exact.as_mut() {
                let e = e.rank(&state).unwrap();
                n += 1;
                if a[0].option == e[0].option {
                    top1 += 1;
                }
                for x in &a {
                    let y = e.iter().find(|y| y.option == x.option).unwrap();
                    maxgap = maxgap.max((x.score - y.score).abs());
                }
            }
            let pick = a[(trial + step) % 16].option.clone();
            state.activities.push(Activity::new(pick, 90.0));
        }
    }
    println!(
        "max_exact={max} beam={beam}: top1 agreement {top1}/{n}, max |score gap| {maxgap:.4}; {}",
        rss()
    );
}

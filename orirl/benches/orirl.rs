//! Benchmarks: the planner from the start state, one full inference (40 sessions over 6
//! tasks: ~300 choices, and a month of a patient who does many short activities, ~520), and ranking 16 options (through a `RankerCache` as the server ranks, which keeps rankers
//! by model; uncached: a new `Ranker` per call; warm: a `Ranker` mid-session).
use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use orirl::catalogue::Catalogue;
use orirl::features::{Counts, Group, Variant};
use orirl::inference::{Estimator, Observation, Settings, infer};
use orirl::planner::{Planner, PlannerOptions};
use orirl::ranking::{Ranker, RankerCache};
use orirl::simulator::{SimulatedPatient, Traits};
use orirl::task::{Task, omega};
use orirl::trajectory::Trajectory;

fn sessions(n: usize) -> (Vec<Task>, Vec<Observation>) {
    sessions_of("back_lover", n)
}

/// `n` sessions of a `preset` patient over the six advice sets in turn.
fn sessions_of(preset: &str, n: usize) -> (Vec<Task>, Vec<Observation>) {
    let tasks = Task::prehab_tasks(600.0);
    let cat = Catalogue::prehab_rsi();
    let mut p = SimulatedPatient::new(Traits::preset(preset).unwrap(), cat.clone(), 5).unwrap();
    let obs = (0..n)
        .map(|i| {
            let task = &tasks[i % 6];
            let log = p.run_session(task).record;
            Observation {
                task: task.name.clone(),
                trajectory: Trajectory::from_record(&log, &cat, 600.0).unwrap(),
            }
        })
        .collect();
    (tasks, obs)
}

fn benches(c: &mut Criterion) {
    let cat = Catalogue::prehab_rsi();
    let tasks = Task::prehab_tasks(600.0);
    let theta = Traits::preset("back_lover").unwrap().theta();
    let w = omega(&theta, 1.0, &tasks[3]);

    c.bench_function("planner_start_state_600s_exact", |b| {
        b.iter(|| {
            let mut p = Planner::new(&cat, 600.0, &w, PlannerOptions::default()).unwrap();
            black_box(p.optimal_feature_sum(&Counts::default()))
        })
    });
    c.bench_function("planner_start_state_600s_beam256", |b| {
        let opts = PlannerOptions {
            max_exact_states: 0,
            beam_width: 256,
        };
        b.iter(|| {
            let mut p = Planner::new(&cat, 600.0, &w, opts).unwrap();
            black_box(p.optimal_feature_sum(&Counts::default()))
        })
    });

    let mid = Counts::default()
        .after(Group::Back, Variant::Standing, 95.0)
        .after(Group::Neck, Variant::Standing, 70.0);
    // As the server ranks: the same model again is answered by its cached `Ranker`.
    let cache = RankerCache::default();
    c.bench_function("ranking_16_options_cold_start_state", |b| {
        b.iter(|| {
            black_box(
                cache
                    .rank(&cat, &tasks[0], &theta, 1.0, &Counts::default())
                    .unwrap(),
            )
        })
    });
    // A model never seen before: a new `Ranker` (planner tables built from scratch) per call.
    c.bench_function("ranking_16_options_uncached_start_state", |b| {
        b.iter(|| {
            let mut r =
                Ranker::new(&cat, &tasks[0], &theta, 1.0, PlannerOptions::default()).unwrap();
            black_box(r.rank(&Counts::default()).unwrap())
        })
    });
    let mut ranker = Ranker::new(&cat, &tasks[0], &theta, 1.0, PlannerOptions::default()).unwrap();
    ranker.rank(&Counts::default()).unwrap();
    c.bench_function("ranking_16_options_warm_mid_session", |b| {
        b.iter(|| black_box(ranker.rank(&mid).unwrap()))
    });

    let (tasks, obs) = sessions(40);
    let mut g = c.benchmark_group("inference_40_sessions_6_tasks");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for est in [Estimator::Likelihood, Estimator::MaxMargin] {
        let s = Settings::builder().estimator(est).build().unwrap();
        g.bench_function(est.as_str(), |b| {
            b.iter(|| black_box(infer(&s, &cat, &tasks, &obs, &mut |_| {}).unwrap()))
        });
    }
    g.finish();

    // A month of a real patient: 40 sessions of many short activities, ~520 choices.
    let (tasks, obs) = sessions_of("short_activities", 40);
    let mut g = c.benchmark_group("inference_40_sessions_6_tasks_520_choices");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    for est in [Estimator::Likelihood, Estimator::MaxMargin] {
        let s = Settings::builder().estimator(est).build().unwrap();
        g.bench_function(est.as_str(), |b| {
            b.iter(|| black_box(infer(&s, &cat, &tasks, &obs, &mut |_| {}).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(orirl_benches, benches);
criterion_main!(orirl_benches);
